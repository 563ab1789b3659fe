description: >-
  Check sea of bench/study_budget.py (neither one of the study's
  nor used for tuning): a rough sea (Hs 0.45 m,
  Tp 12.5 s) that drops to a calm one (Hs 0.25 m, Tp 9.5 s) between 800 s and 1400 s.
points:
  - {t_s: 800, Hs_m: 0.45, Tp_s: 12.5}
  - {t_s: 1400, Hs_m: 0.25, Tp_s: 9.5}
