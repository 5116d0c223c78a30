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
