"""Marker conventions of the common gait protocols as ONE table (data, not code branches).

    CONVENTIONS: {convention name: {canonical base: (label bodies, …)}}

A file label is normalised (`markers.normalise_label`: `Subject:` prefix dropped, case folded,
separators `_ . - space` removed, the side letter or word split off at either end) to a side and a
body; the body is looked up here. `SACR` is unsided. Canonical bases (Plug-in Gait style):

    ASI PSI SACR   anterior / posterior superior iliac spines, sacrum (or mid-PSIS)
    KNE KNM        lateral / medial femoral epicondyle (or condyle)
    ANK MED        lateral / medial malleolus
    HEE            heel (calcaneus)
    TOE            toe: 2nd metatarsal head / toe tip (Plug-in Gait TOE sits on the 2nd met head)
    MT1 MT5        1st / 5th metatarsal heads
    THI TIB        thigh and shank (tibia) markers or wands

Sources: Plug-in Gait (Vicon PiG lower body, Davis 1991 marker set as Vicon names it); Helen
Hayes / Motion Analysis (Kadaba 1990; Cortex names `R.Knee`, `R.Ankle`, `R.Heel`, `R.Toe`, `RTO`,
`V.Sacral`); CAST / ISB as Qualisys exports it (Cappozzo 1995, Wu 2002: `L_IAS`, `L_IPS`, `L_FLE`,
`L_FME`, `L_FAL`, `L_TAM`, `L_FCC`, `L_FM1/2/5`); BTS / Davis (BTS SMART protocol labels, lower
case with spaces: `r asis`, `sacrum`, `r knee 1`, `r mall`, `r heel`, `r met`); Codamotion
(`L.ASIS`, `L.PSIS`, `L.Knee`, `L.Ankle`, `L.Heel`, `L.Toe`, `L.MT5`; wand markers are not
landmarks and are not listed); Cleveland / Visual3D (`RLFC`/`RMFC` femoral condyles, `RLMA`/`RMMA`
malleoli, `RLKN`/`RMKN`, `RCAL` heel, `RPM1`/`RMT1`/`RMT2`/`RMT5`). "spelled out" holds the names
people type (`left knee`, `lateral malleolus`, …), which name no convention.
"""

from __future__ import annotations

SPELLED_OUT = "spelled out"

CONVENTIONS: dict[str, dict[str, tuple[str, ...]]] = {
    "Plug-in Gait": {
        "ASI": ("asi",),
        "PSI": ("psi",),
        "SACR": ("sacr",),
        "KNE": ("kne",),
        "KNM": ("knm", "kne2", "mkne", "kmed", "knem", "knemed"),
        "ANK": ("ank",),
        "MED": ("med", "ankm", "mank", "ank2", "ankmed", "ankme", "ankm2"),
        "HEE": ("hee",),
        "TOE": ("toe",),
        "MT1": ("mt1",),
        "MT5": ("mt5",),
        "THI": ("thi",),
        "TIB": ("tib",),
    },
    "Helen Hayes / Motion Analysis": {
        "SACR": ("vsac", "vsacral", "sacral"),
        "ASI": ("asis",),
        "KNE": ("knee",),
        "ANK": ("ankle",),
        "HEE": ("heel",),
        "TOE": ("toe", "to"),
        "THI": ("thigh",),
        "TIB": ("shank", "tibia"),
    },
    "CAST / ISB (Qualisys)": {
        "ASI": ("ias",),
        "PSI": ("ips", "pis"),
        "KNE": ("fle", "lfe"),
        "KNM": ("fme", "mfe"),
        "ANK": ("fal",),
        "MED": ("tam",),
        "HEE": ("fcc",),
        "TOE": ("fm2", "fm2h"),
        "MT1": ("fm1", "fmh1"),
        "MT5": ("fm5",),
    },
    "BTS / Davis": {
        "ASI": ("asis",),
        "SACR": ("sacrum",),
        "KNE": ("knee1", "knee"),
        "ANK": ("mall",),
        "HEE": ("heel",),
        "MT5": ("met",),
        "THI": ("bar1",),
        "TIB": ("bar2",),
    },
    "Codamotion": {
        "ASI": ("asis",),
        "PSI": ("psis",),
        "KNE": ("knee",),
        "ANK": ("ankle",),
        "HEE": ("heel",),
        "TOE": ("toe",),
        "MT1": ("mt1", "met1"),
        "MT5": ("mt5", "met5"),
    },
    "Cleveland / Visual3D": {
        "ASI": ("asi", "asis"),
        "PSI": ("psi", "psis"),
        "SACR": ("sacr",),
        "KNE": ("lfc", "lkn", "lfe", "knl"),
        "KNM": ("mfc", "mkn"),
        "ANK": ("lma", "lmal"),
        "MED": ("mma", "mmal"),
        "HEE": ("cal", "calc"),
        "TOE": ("mt2",),
        "MT1": ("pm1", "mt1"),
        "MT5": ("mt5",),
    },
    SPELLED_OUT: {
        "ASI": ("antsupiliacspine", "antsupiliac", "anteriorsuperioriliacspine"),
        "PSI": ("postsupiliacspine", "posteriorsuperioriliacspine"),
        "SACR": ("sac", "sacralwand", "midpsis", "midpsi"),
        "KNE": (
            "knelat",
            "kneelat",
            "latknee",
            "lateralknee",
            "latepicondyle",
            "lateralepicondyle",
            "latfemepicondyle",
            "kneelateral",
        ),
        "KNM": (
            "kneem",
            "kneemed",
            "medknee",
            "medialknee",
            "kneemedial",
            "medepicondyle",
            "medialepicondyle",
            "medfemepicondyle",
        ),
        "ANK": ("ankl", "anklat", "anklelat", "latmal", "latmalleolus", "lateralmalleolus", "anklelateral"),
        "MED": ("anklemed", "medmal", "medmalleolus", "medialmalleolus", "anklemedial"),
        "HEE": ("calcaneus",),
        "TOE": ("toetip",),
        "MT1": ("mth1", "mh1", "1stmet", "firstmet", "toe1", "mt1h"),
        "MT5": ("mth5", "mh5", "vmh", "5thmet", "fifthmet", "mt5h"),
        "THI": ("thighwand",),
        "TIB": ("tibiawand", "shankwand"),
    },
}

UNSIDED = ("SACR",)
SIDED = ("ASI", "PSI", "KNE", "KNM", "ANK", "MED", "HEE", "TOE", "MT1", "MT5", "THI", "TIB")


def body_index() -> dict[tuple[bool, str], tuple[str, tuple[str, ...]]]:
    """{(sided, body): (canonical base, conventions listing it)}; a body naming two different
    bases would be a table error (checked by the tests)."""
    index: dict[tuple[bool, str], tuple[str, tuple[str, ...]]] = {}
    for convention, bases in CONVENTIONS.items():
        for base, bodies in bases.items():
            for body in bodies:
                key = (base not in UNSIDED, body)
                known_base, names = index.get(key, (base, ()))
                if known_base != base:
                    raise ValueError(f"marker table: body {body!r} names both {known_base} and {base}")
                index[key] = (base, names + (convention,))
    return index
