"""bayes_casnsc: context-aware pedestrian motion prediction (ASNSC / CASNSC)."""
