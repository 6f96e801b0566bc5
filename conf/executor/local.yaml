# a process pool on this machine; workers: 0 means all cores
name: local
workers: 0
address: null
