description: >-
  Check sea of bench/study_budget.py (neither one of the study's
  nor used for tuning): a moderate sea (Hs 0.3 m,
  Tp 10.5 s) with two short rough spells (Hs 0.5 m, Tp 12.5 s) around 900 s and 2100 s.
points:
  - {t_s: 0, Hs_m: 0.30, Tp_s: 10.5}
  - {t_s: 700, Hs_m: 0.30, Tp_s: 10.5}
  - {t_s: 900, Hs_m: 0.50, Tp_s: 12.5}
  - {t_s: 1100, Hs_m: 0.30, Tp_s: 10.5}
  - {t_s: 1900, Hs_m: 0.30, Tp_s: 10.5}
  - {t_s: 2100, Hs_m: 0.50, Tp_s: 12.5}
  - {t_s: 2300, Hs_m: 0.30, Tp_s: 10.5}
