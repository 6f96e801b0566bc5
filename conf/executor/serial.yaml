# run tasks one after the other in this process
name: serial
workers: 1
address: null
# seconds a dask scheduler at address has to complete dask's handshake
timeout: 10.0
