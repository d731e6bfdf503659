"""Nastran data in, a plain :class:`FEModel` out.

pyNastran and MYSTRAN are used only inside this package.
"""
