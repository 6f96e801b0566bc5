# select the static15 system for single runs; its parameters are under systems.static15
name: static15
