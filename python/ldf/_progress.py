"""Progress adapters: a tqdm-like bar (``update`` and ``total``) as a callable."""


def bar_callback(bar):
    """A callable taking the fraction done that moves ``bar`` to it."""
    total = bar.total if bar.total else 1.0
    state = {"done": 0.0}

    def report(fraction: float) -> None:
        target = fraction * total
        step = target - state["done"]
        if step > 0:
            bar.update(step)
            state["done"] = target

    return report
