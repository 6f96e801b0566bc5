# SINS that forgets between worlds (systems.sins_forget: sins.library_across_worlds=false, 20 cases of 15):
# its library emptied at every world, adaptation within a world kept
name: sins_forget
