# select the staticH system for single runs; its parameters are under systems.staticH
name: staticH
