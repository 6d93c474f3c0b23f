# MVC against the maximal isometric stress: is it proportional, as the paper says?
name: sigma_max
description: sigma_max from 35 to 105 N/cm^2 (half to 1.5 times de Bruijn 2016's 70 N/cm^2).
sampling:
  method: grid
parameters:
  sigma_max: {values: [3.5e+5, 4.5e+5, 5.5e+5, 6.0e+5, 7.0e+5, 8.0e+5, 9.0e+5, 1.05e+6]}
outputs: [mvc]
