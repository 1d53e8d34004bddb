# Adams-Bashforth 2 with a forward-Euler first step per floe.
plugin: ab2
every: 1
