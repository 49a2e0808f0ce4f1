# The variants of `usvlab ablation` (a policies file: label -> {kind, params, description}).
# "paper-literal" reads Section 3 of the paper as written: a search at every sample, the paper's
# Step-1 duties, the raw cost of eq. (16), no safety margin and an immediate hand-back.
# "persistence only" keeps everything literal but for persistent decisions and the hand-back
# with hysteresis (pvo's later additions pinned off: no progress review, the command predicted
# as a constant course, no cone hysteresis, vo's review gain). The defaults are usvlab's
# (docs/conventions.md).
vo_paper_literal:
  kind: vo
  description: "vo, paper-literal"
  params: {decision: every_sample, handback: immediate, colreg_duties: paper, cost_scale: paper, safety_margin: 0.0,
           escape_horizon: null, review_period: null}
vo_persistence_only:
  kind: vo
  description: "vo, persistence only"
  params: {decision: persistent, handback: clear, handback_requires_opening: false, colreg_duties: paper, cost_scale: paper,
           safety_margin: 0.0, escape_horizon: null, review_period: null}
vo:
  kind: vo
  description: "vo (defaults)"
pvo_paper_literal:
  kind: pvo
  description: "pvo, paper-literal"
  params: {decision: every_sample, handback: immediate, colreg_duties: paper, cost_scale: paper, safety_margin: 0.0,
           escape_horizon: null, review_period: null, progress_review: false, guidance_prediction: command,
           decision_hysteresis: 0.0, review_gain: 2.0, speed_tolerance: null}
pvo_persistence_only:
  kind: pvo
  description: "pvo, persistence only"
  params: {decision: persistent, handback: clear, handback_requires_opening: false, colreg_duties: paper, cost_scale: paper,
           safety_margin: 0.0, escape_horizon: null, review_period: null, progress_review: false,
           guidance_prediction: command, decision_hysteresis: 0.0, review_gain: 2.0, speed_tolerance: null}
pvo_handback_once_past:
  kind: pvo
  description: "pvo, hand back once past"
  params: {handback_requires_opening: true}
pvo:
  kind: pvo
  description: "pvo (defaults)"
sbg_srf:
  kind: sbg_srf
  description: "sbg_srf (defaults)"
