kind: deltatune-bounds
bounds:
  l_d: {value: 1.5, unit: N m}
