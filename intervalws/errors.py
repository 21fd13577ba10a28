"""Exceptions raised by intervalws.

Every problem found in a robot description is a :class:`ModelError` that names the file,
the field and what is wrong, e.g.::

    orthoglide.toml: field 'equations[2]': unknown symbol 'rho4' at column 12
"""

__all__ = ["ModelError"]


class ModelError(ValueError):
    """An invalid robot model (TOML file or a Model built in Python).

    Parameters
    ----------
    file : str
        The model file, or ``"<python>"`` for a model built with ``Model.from_sympy``,
        or ``"<string>"`` for an expression parsed on its own.
    field : str
        The field that is wrong, e.g. ``"equations[2]"``, ``"bounds.x"``, ``"parameters.L"``.
    problem : str
        What is wrong (what was expected, what was given).

    Examples
    --------
    >>> err = ModelError("robot.toml", "bounds.x", "lower bound 2 is not below upper bound 1")
    >>> str(err)
    "robot.toml: field 'bounds.x': lower bound 2 is not below upper bound 1"
    >>> isinstance(err, ValueError)
    True
    """

    def __init__(self, file, field, problem):
        self.file = str(file)
        self.field = str(field)
        self.problem = str(problem)
        super().__init__(f"{self.file}: field '{self.field}': {self.problem}")

    def __reduce__(self):
        return (type(self), (self.file, self.field, self.problem))
