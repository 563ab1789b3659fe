description: >-
  Six hours of a sea that changes with the weather: two rougher spells (Hs up to 0.55 m and
  0.45 m) and a calm one (Hs 0.22 m) around the paper's sea, periods following the heights.
points:
  - {t_s: 0, Hs_m: 0.35, Tp_s: 11.66}
  - {t_s: 2400, Hs_m: 0.40, Tp_s: 12.0}
  - {t_s: 4800, Hs_m: 0.55, Tp_s: 13.5}
  - {t_s: 7200, Hs_m: 0.42, Tp_s: 12.0}
  - {t_s: 10800, Hs_m: 0.22, Tp_s: 8.5}
  - {t_s: 14400, Hs_m: 0.30, Tp_s: 10.5}
  - {t_s: 18000, Hs_m: 0.45, Tp_s: 12.5}
  - {t_s: 21600, Hs_m: 0.35, Tp_s: 11.66}
