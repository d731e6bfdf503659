"""activemirror.studies.design: controller design on the modal engine (study §7).

Module map:

``control_limit``  the lowest mirror control frequency that keeps the ±200 nm requirement, per command rate
``gain_tuning``    PD² gains: a Ziegler–Nichols start from the ultimate gain, then a seeded Monte Carlo search
"""
