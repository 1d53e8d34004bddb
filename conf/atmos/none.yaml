# No atmos forcing: its drag term is skipped.
field: none
