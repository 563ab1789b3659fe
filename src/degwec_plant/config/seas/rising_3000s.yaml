description: >-
  A sea that gets rougher: from a calm Hs 0.25 m, Tp 9.5 s to Hs 0.5 m, Tp 12.5 s between
  300 s and 2700 s of a 3000 s run.
points:
  - {t_s: 300, Hs_m: 0.25, Tp_s: 9.5}
  - {t_s: 2700, Hs_m: 0.50, Tp_s: 12.5}
