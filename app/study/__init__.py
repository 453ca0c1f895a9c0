"""`gaitlab study`: a cohort processed and fitted end to end (docs/study.md).

manifest   MANIFEST (CSV, JSON or a folder of subjects) -> [SubjectDocument]
store      the study folder: one document per trial and fit, keyed by input hash and code
           version, written atomically (temp + rename)
runner     every subject processed and fitted in worker processes, with progress
report     the cohort report (thesis Tables 6.1-6.3, 6.5, Figures 6.15-6.17) as JSON, CSV, HTML
remote     the same study through a running service's queue (--url), or imported into it
"""
