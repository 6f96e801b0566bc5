# dask.distributed: address of a running scheduler (tcp://host:8786), or null for a LocalCluster
name: dask
workers: 0
address: null
# seconds a dask scheduler at address has to complete dask's handshake
timeout: 10.0
