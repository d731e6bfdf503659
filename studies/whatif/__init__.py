"""activemirror.studies.whatif: what-if studies on the structure and plant comparisons.

Module map:

``hinge_whatif``    the linearized petal-hinge modes of a changed structure on the Exudyn FFRF system
``hinge_sweep``     sweeps of hinge stiffness and damping, with figures and a resumable summary
``compare_plants``  the modal engine, the Exudyn Guyan path and the FFRF system on one command history
``cli``             the ``hinge-whatif`` subcommand
"""
