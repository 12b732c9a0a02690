"""The marker registry: canonical names, segments, aliases per vendor set, matching of real label lists."""
import pytest

from _paths import MOCAP
from posture.io._trc import read_trc
from skeletons.markers import (MARKERSETS, canonical_name, markers, match_markerset, model_output_labels,
                               normalise_label, registry)
from skeletons.errors import PostureError

#: the landmark names the skeleton places markers with, by segment
LANDMARKS = {
    "head": "LFHD RFHD LBHD RBHD VERT LTMP RTMP",
    "thorax": "C7 T10 T8 CLAV STRN RBAK LSTN RSTN LSHO RSHO",
    "pelvis": "LASI RASI LPSI RPSI SACR LHJC RHJC",
    "upper_arm": "LELB RELB LMEL RMEL",
    "forearm": "LWRA RWRA LWRB RWRB",
    "hand": "LFIN RFIN LMC5 RMC5",
    "thigh": "LKNE RKNE LKNM RKNM",
    "shank": "LANK RANK LANM RANM",
    "foot": "LHEE RHEE LTOE RTOE LMT5 RMT5",
}
CLUSTERS = "LTHI LTHI2 LTHI5 RTHI4 LTIB LTIB4 RTIB2 LUPA LUPA2 LFRM RFRM2 HEAD1 HEAD3".split()


def test_canonical_landmarks_exist_with_segment_side_and_kind():
    table = {m.name: m for m in registry()}
    for segment, names in LANDMARKS.items():
        for name in names.split():
            m = table[name]
            assert m.segment == segment, name
            side = "none" if name == "RBAK" else {"L": "l", "R": "r"}.get(name[0], "none")  # RBAK: one marker
            assert m.side == side, name
            assert m.kind in ("landmark", "virtual"), name
    assert table["LHJC"].kind == "virtual" and table["RASI"].side == "r" and table["C7"].side == "none"
    for name in CLUSTERS:
        assert table[name].kind == "cluster", name
    assert len(table) == len(registry())  # names are unique


@pytest.mark.parametrize("label, name", [
    # Plug-in Gait, with subject prefix and any case
    ("LASI", "LASI"), ("Subject01:RKNE", "RKNE"), ("lfhd", "LFHD"), ("LKNEin", "LKNM"),
    # Helen Hayes / Motion Analysis dotted and short names
    ("R.ASIS", "RASI"), ("V.Sacral", "SACR"), ("R.Knee.Medial", "RKNM"), ("L.Ankle.Medial", "LANM"),
    ("R.Offset", "RBAK"), ("VSAC", "SACR"), ("RSHA", "RTIB"), ("L.Foot.Lateral", "LMT5"),
    # OpenSim gait2354/2392
    ("R.Acromium", "RSHO"), ("Top.Head", "VERT"), ("R.Thigh.Upper", "RTHI"), ("R.Thigh.Front", "RTHI2"),
    ("L.Thigh.Rear", "LTHI3"), ("R.Knee.Lat", "RKNE"), ("L.Shank.Front", "LTIB2"), ("R.Toe.Tip", "RTOE"),
    ("L.Temple", "LTMP"), ("Sternum", "STRN"),
    # OpenCap / STS1
    ("r.ASIS", "RASI"), ("L.PSIS", "LPSI"), ("L_Shoulder", "LSHO"), ("R_Sternum", "RSTN"), ("r_thigh1", "RTHI"),
    ("r_thigh5", "RTHI5"), ("r_sh2", "RTIB2"), ("r_sh4", "RTIB4"), ("r_shank_antsup", "RTIB"), ("L_humerus", "LUPA"),
    ("L_forearm", "LFRM"), ("R_elbow_lat", "RELB"), ("R_elbow_med", "RMEL"), ("R_wrist_radius", "RWRA"),
    ("R_wrist_ulna", "RWRB"), ("r_knee", "RKNE"), ("r_mknee", "RKNM"), ("r_ankle", "RANK"), ("r_mankle", "RANM"),
    ("r_calc", "RHEE"), ("r_toe", "RTOE"), ("r_5meta", "RMT5"), ("R_HJC", "RHJC"), ("R_HJC_reg", "RHJC_REG"),
    # ISB-style (BTK Anto.trc) and kineticstoolkit cluster names
    ("IJ", "CLAV"), ("PX", "STRN"), ("T8", "T8"), ("R.Epi.Lat", "RELB"), ("L.Epi.Med", "LMEL"),
    ("R.Wrist.Rad", "RWRA"), ("R.Wrist.Ulna", "RWRB"), ("R.D2M1", "RFIN"), ("R.D5M1", "RMC5"), ("R.Acromion", "RSHO"),
    ("Head2", "HEAD2"), ("ArmL3", "LUPA3"), ("ForearmR1", "RFRM"), ("LateralEpicondyleR", "RELB"),
    # Anto.trc's R.Arm / L.Arm sit half way down the forearm (they were read as the upper arm's RUPA2 / LUPA2)
    ("R.Arm", "RFRM2"), ("L.Arm", "LFRM2"), ("ArmR2", "RUPA2"),
])
def test_aliases_map_to_canonical_names(label, name):
    assert canonical_name(label) == name


@pytest.mark.parametrize("label", ["Probe1", "R.Poignee", "WheelchairFront", "", "LASIX", "knee"])
def test_unknown_labels_have_no_canonical_name(label):
    assert canonical_name(label) is None


def test_normalisation_ignores_case_prefix_and_separators():
    assert normalise_label("Subject:R.Knee.Medial") == normalise_label("r_knee-medial") == "rkneemedial"


@pytest.mark.parametrize("rel, expected, unmatched", [
    ("nimblephysics/data/grf/Subject4/MarkerData/STS1.trc", "opencap", []),
    ("opensim-models/Pipelines/Gait2354_Simbody/subject01_static.trc", "opensim_gait", []),
    ("BTKData/Input/TRCSamples/Gait.trc", "helen_hayes", []),
    ("BTKData/Input/TRCSamples/Anto.trc", "isb",
     ["R.Poignee", "R.Dossier", "L.Poignee", "L.Dossier", "R.Roue", "L.Roue",
      "R.AngulusAcromio", "R.HeadHum", "L.AngulusAcromio", "L.HeadHum"]),
])
def test_match_markerset_on_real_label_lists(rel, expected, unmatched):
    labels = read_trc(MOCAP / rel).labels
    name, matched, left = match_markerset(labels)
    assert name == expected
    assert left == unmatched                         # kept in file order, never dropped
    assert len(matched) + len(left) == len(labels)


def test_match_markerset_plug_in_gait_and_unknown():
    pig = "LFHD RFHD LBHD RBHD C7 T10 CLAV STRN RBAK LSHO LELB LWRA LWRB LFIN LASI RASI LPSI RPSI LTHI LKNE".split()
    assert match_markerset(pig)[0] == "pig"
    assert match_markerset(["RFT1", "RFT2", "PV1", "TR2"]) == ("unknown", {}, ["RFT1", "RFT2", "PV1", "TR2"])
    assert match_markerset([])[0] == "unknown"
    # forcing a set: only its aliases count
    name, matched, left = match_markerset(["R.ASIS", "r_knee"], "opencap")
    assert name == "opencap" and matched == {"R.ASIS": "RASI", "r_knee": "RKNE"} and left == []
    name, matched, left = match_markerset(["R.Acromium", "RSHO"], "opencap")
    assert matched == {"RSHO": "RSHO"} and left == ["R.Acromium"]
    with pytest.raises(PostureError, match="marker set 'vicon' is unknown. Use one of pig, helen_hayes"):
        match_markerset(["LASI"], "vicon")


def test_model_outputs_need_the_whole_quartet():
    labels = ["LASI", "PELO", "PELA", "PELL", "PELP", "RFOO", "CentreOfMass", "LHipAngles"]
    assert model_output_labels(labels) == ["PELO", "PELA", "PELL", "PELP", "CentreOfMass"]


def test_markers_filter_by_segment_side_kind():
    assert markers(segment="pelvis", side="l", kind="landmark") == ["LASI", "LPSI"]
    assert set(markers(segment="head", kind="cluster")) == {"HEAD1", "HEAD2", "HEAD3"}
    assert set(MARKERSETS) == {"pig", "helen_hayes", "opensim_gait", "opencap", "isb"}
