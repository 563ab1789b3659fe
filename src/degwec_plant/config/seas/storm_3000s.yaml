description: >-
  A storm that builds and decays within a 3000 s run: the paper's sea (Hs 0.35 m, Tp 11.7 s)
  for the first 600 s, rising to Hs 0.55 m with a longer period at 1500 s, back to the
  paper's sea by 2400 s.
points:
  - {t_s: 0, Hs_m: 0.35, Tp_s: 11.66}
  - {t_s: 600, Hs_m: 0.35, Tp_s: 11.66}
  - {t_s: 1500, Hs_m: 0.55, Tp_s: 13.0}
  - {t_s: 2400, Hs_m: 0.35, Tp_s: 11.66}
