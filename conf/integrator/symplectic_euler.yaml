# Semi-implicit (symplectic) Euler: kick then drift; bounded energy for stiff contacts.
plugin: symplectic_euler
every: 1
