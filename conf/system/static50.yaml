# select the static50 system for single runs; its parameters are under systems.static50
name: static50
