description: >-
  Check sea of bench/study_budget.py, written when the budget rule's sea-state conversion
  and index limit were added, and first run with the final defaults (not used to choose
  them): a long-period swell (Hs 0.3 m, Tp 15 s) for 1000 s, then a wind sea building to
  Hs 0.45 m, Tp 11 s by 1800 s and held.
points:
  - {t_s: 0, Hs_m: 0.30, Tp_s: 15.0}
  - {t_s: 1000, Hs_m: 0.30, Tp_s: 15.0}
  - {t_s: 1800, Hs_m: 0.45, Tp_s: 11.0}
