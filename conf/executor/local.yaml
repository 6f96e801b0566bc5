# a process pool on this machine; workers: 0 means all cores
name: local
workers: 0
address: null
# seconds a dask scheduler at address has to complete dask's handshake
timeout: 10.0
