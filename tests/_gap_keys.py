"""The keys of a gap diagnosis document (``posture gap ... --json``, diagnosis.json; docs/json.md)."""

DOCUMENT = ["schema", "domain", "gap", "where", "ranking", "verdict"]
GAP = {"metric", "base_train", "base_heldout", "discrepancy_heldout", "noise_floor", "heldout_floor", "closable",
       "held_out"}
#: the kinematics document's gap also says where the skeleton's hips came from (null: the static trial's) and
#: which markers' misfit has an offset's signature
GAP_KINEMATICS = GAP | {"hips", "marker_offsets"}
#: the keys of each of those markers
MARKER_OFFSET = ["marker", "segment", "offset_m", "size_m", "purity", "chi2_gain", "beyond_placement"]
RANKING = {"effect", "place", "heldout_error", "closure", "closure_ci", "explained_share", "explained_share_ci",
           "local_share", "salience", "criterion", "edf", "params"}
VERDICT = {"effect", "place", "confidence", "closure", "explained_share", "explained_share_ci", "discrepancy_share",
           "unexplained", "leader", "identifiable", "next_measurement", "reason", "named_by", "trend_share"}
