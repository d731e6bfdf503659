"""activemirror.studies.campaign: the reference campaign of study §11 and its report.

Module map:

``cases``           every shipped study file run on one model and compared with the study's statements
``report``          the campaign report: one markdown file with its figures beside it
``noise_substeps``  simulation 9 at 10 kHz with sub-steps (Fig. 40): operating loop, stability, precision
"""
