"""People driving the NV: the paper authors' human-in-the-loop logs (:mod:`.hil_log`), the
authors' imputation as a reference (:mod:`.authors`) and the human-prediction benchmark
(:mod:`.benchmark`)."""
