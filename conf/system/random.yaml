# select the random system for single runs; its parameters are under systems.random
name: random
