"""activemirror.studies.identify: the stiffness-identification workflow on a model (study §9, §11).

The numerical core (eqs. (38)–(46)) is :mod:`activemirror.identification`; this package runs it on the
closed-loop engine. Module map:

``workflow``     model in, identified stiffness K̄_I [N/m] and offsets F₀ [N] out (``activemirror identify``)
``closed_loop``  the closed-loop runs of the workflow and the precision with K̄_I in the feedforward
``noise_study``  the effect of the identification noise on the closed-loop precision (Fig. 39)
``cli``          the ``identify`` subcommand
"""
