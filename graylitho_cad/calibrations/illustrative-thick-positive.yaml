# graylitho-cad fitted contrast curve. Written by `graylitho calibrate`.
# ILLUSTRATIVE, NOT MEASURED: do not use it for real exposures.
format: graylitho-calibration
version: 1
name: illustrative-thick-positive
illustrative: true
model: poly
model_summary: 0 up to threshold_gray, then a degree-4 Bernstein polynomial with non-negative, non-decreasing
  coefficients (non-negative least squares)
parameters:
  threshold_gray: 9.945378151260504
  degree: 4
  gray_scale: 150.0
  coefficients: [0.0, 14.045712811596985, 19.2488397986021, 23.367774778314114, 25.309831614785328]
g_max: 255
measured_gray: [1, 150]
valid_gray: [10, 150]
depth_range_um: [0.0, 25.309832]
residuals:
  rms_um: 0.242004
  max_um: 0.521663
cv:
  method: leave-one-out over interior points
  chosen: poly
  selected_by: auto
  models:
    hd:
      rms_um: 0.614432
      max_um: 2.229517
    sigmoid:
      rms_um: 0.403151
      max_um: 1.417728
    poly:
      rms_um: 0.264009
      max_um: 0.575877
    pchip:
      rms_um: 0.331529
      max_um: 0.673067
points:
  gray: [1, 4, 7, 10, 13, 16, 19, 22, 25, 28, 31, 34, 37, 41, 44, 47, 50, 53, 56, 59, 62, 65, 68, 71,
    74, 77, 80, 83, 86, 89, 92, 95, 98, 101, 104, 107, 110, 114, 117, 120, 123, 126, 129, 132, 135, 138,
    141, 144, 147, 150]
  depth_um: [0.26, 0.41, 0.29, 0.0, 0.83, 2.32, 3.61, 4.56, 5.89, 6.59, 7.49, 8.03, 8.79, 10.53, 10.95,
    11.89, 12.06, 12.98, 13.43, 14.2, 15.23, 15.22, 16.02, 16.74, 17.05, 17.66, 18.15, 18.77, 19.0, 19.6,
    19.96, 20.45, 20.78, 21.5, 21.27, 22.07, 21.99, 22.26, 23.1, 22.97, 23.25, 23.26, 23.34, 24.26, 24.04,
    24.75, 25.23, 24.95, 24.89, 25.46]
  std_um: [0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25,
    0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25,
    0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25, 0.25]
  fit_um: [0.0, 0.0, 0.0, 0.021903, 1.200442, 2.332131, 3.418732, 4.461963, 5.463496, 6.424959, 7.347935,
    8.233963, 9.084537, 10.165982, 10.939387, 11.681994, 12.395104, 13.07997, 13.737804, 14.369773, 14.976996,
    15.56055, 16.121468, 16.660735, 17.179295, 17.678044, 18.157836, 18.619479, 19.063735, 19.491325,
    19.902921, 20.299153, 20.680605, 21.047817, 21.401284, 21.741457, 22.068741, 22.485687, 22.784223,
    23.070899, 23.345927, 23.609474, 23.861663, 24.10257, 24.33223, 24.55063, 24.757714, 24.95338, 25.137483,
    25.309832]
  residual_um: [0.26, 0.41, 0.29, -0.021903, -0.370442, -0.012131, 0.191268, 0.098037, 0.426504, 0.165041,
    0.142065, -0.203963, -0.294537, 0.364018, 0.010613, 0.208006, -0.335104, -0.09997, -0.307804, -0.169773,
    0.253004, -0.34055, -0.101468, 0.079265, -0.129295, -0.018044, -0.007836, 0.150521, -0.063735, 0.108675,
    0.057079, 0.150847, 0.099395, 0.452183, -0.131284, 0.328543, -0.078741, -0.225687, 0.315777, -0.100899,
    -0.095927, -0.349474, -0.521663, 0.15743, -0.29223, 0.19937, 0.472286, -0.00338, -0.247483, 0.150168]
source:
  file: illustrative-thick-positive.csv
  sha256: a84970cd150606edf514119b6d3bf68fece269ab84b97f656d8ce2f549ffa817
metadata:
  name: illustrative-thick-positive
  illustrative: true
  resist: ma-P 1275G (shape only, not measured)
  thickness: 30.0
  machine: DMD maskless projector (illustrative)
  objective: 10x (illustrative)
  exposure_time: illustrative
  led_power: illustrative
  developer: ma-D 331/S (illustrative)
  development_time: illustrative
  date: '2025-01-01'
  notes: 'Synthetic points: depth = 30 * (1 - exp(-(g - 10) / 75)) um above a threshold at gray 10, 0
    below it, plus Gaussian noise of 0.25 um (numpy default_rng(2024)), clipped at 0 and rounded to 0.01
    um; 50 levels floor(linspace(1, 150, 50) + 0.5).'
