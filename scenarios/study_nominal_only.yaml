# Future-work study (paper Section V.A, VII): the paper's case with the nominal controller alone
# (observer feed-forward + sliding mode, no CBF safety filter), to compare against `paper`.
base: paper.yaml
name: study_nominal_only
description: The paper's case without the safety filter (nominal Lyapunov law + observer only).
control: {mode: nominal}
