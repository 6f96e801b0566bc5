# select the sins system for single runs; its parameters are under systems.sins
name: sins
