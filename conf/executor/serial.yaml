# run tasks one after the other in this process
name: serial
workers: 1
address: null
