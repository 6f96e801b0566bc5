# select a policy (policy.target=module:function, a callable from observation to action) as the system of single runs
name: policy
