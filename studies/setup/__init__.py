"""activemirror.studies.setup: one study from its YAML file to the objects the engine runs.

Module map:

``config``          the study file parsed strictly into frozen dataclasses (units in every key)
``catalogue``       the shipped study files
``study``           one study run: model, plant, controllers, history, results, figures, summary row
``preflight``       checks before a run: the study against its model, the commands against the limits, stability
``plants``          the Exudyn plants (FFRF system, Guyan path) of a built model
``hinges``          petal-hinge connector changes on the FFRF structure
``stiffness_file``  the identified-stiffness file ``stiffness.h5``
"""
