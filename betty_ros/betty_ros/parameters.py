"""Parameter validation for the nodes' on-set callbacks (no side effects there)."""
from rcl_interfaces.msg import SetParametersResult


def parameter_guard(check):
    """An on-set-parameters callback refusing the first value `check(name, value)` objects
    to (check returns an error text, or '' / None if the value is fine)."""
    def on_set(params):
        for p in params:
            error = check(p.name, p.value)
            if error:
                return SetParametersResult(successful=False, reason=error)
        return SetParametersResult(successful=True)
    return on_set


def declare_table(node, table) -> None:
    """Declare every parameter of a table {name: spec} (spec: .default, .description,
    .constraints, .choices, .lo, .hi; betty_description.command_params) on `node`, the
    bounds in each descriptor (a floating-point range, or the allowed values as text)."""
    from rcl_interfaces.msg import FloatingPointRange
    from rcl_interfaces.msg import ParameterDescriptor
    for name, spec in table.items():
        bounds = [] if spec.choices else [FloatingPointRange(from_value=spec.lo,
                                                             to_value=spec.hi)]
        node.declare_parameter(name, spec.default, ParameterDescriptor(
            description=spec.description, additional_constraints=spec.constraints,
            floating_point_range=bounds))
