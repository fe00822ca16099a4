# Future-work study (paper Section VII, "re-evaluated sea states"): the paper's case in a rougher
# North Sea state, Hs = 3.0 m, Tp = 8.0 s.
base: paper.yaml
name: study_rough_sea
description: The paper's case in Hs 3.0 m / Tp 8.0 s waves.
waves: {hs_m: 3.0, tp_s: 8.0}
