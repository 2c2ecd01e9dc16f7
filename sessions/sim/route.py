"""Routes: legs in 1-based cell numbers (``"1-60,60-1"``), their endpoints in metres, their checks."""

from __future__ import annotations


def parse_route(text: str) -> list[tuple[int, int]]:
    """``"1-60,60-1"`` → ``[(1, 60), (60, 1)]``; ValueError naming the bad leg."""
    legs: list[tuple[int, int]] = []
    if not text.strip():
        raise ValueError("empty route; expected legs like '1-60,60-1'")
    for part in text.split(","):
        bits = part.strip().split("-")
        try:
            if len(bits) != 2:
                raise ValueError
            a, b = int(bits[0]), int(bits[1])
        except ValueError:
            raise ValueError(
                f"route leg {part.strip()!r} is not FROM-TO with cell numbers, e.g. '1-60'"
            ) from None
        if a < 1 or b < 1:
            raise ValueError(f"route leg {part.strip()!r}: cell numbers start at 1")
        if a == b:
            raise ValueError(f"route leg {part.strip()!r} goes nowhere (from and to are the same cell)")
        legs.append((a, b))
    return legs


def format_route(route: list[tuple[int, int]]) -> str:
    """``[(1, 60), (60, 1)]`` → ``"1-60,60-1"``."""
    return ",".join(f"{a}-{b}" for a, b in route)


def leg_endpoints_m(leg: tuple[int, int], cell_length_m: float) -> tuple[float, float]:
    """Start and end position of a leg: a→b walks from the outer edge of cell a to the outer edge of cell b.

    Rightwards (a < b): (a − 1) G → b G; leftwards (a > b): a G → (b − 1) G.
    """
    a, b = leg
    if a < b:
        return (a - 1) * cell_length_m, b * cell_length_m
    return a * cell_length_m, (b - 1) * cell_length_m


def check_route(route: list[tuple[int, int]], n_cells: int, cell_length_m: float) -> None:
    """ValueError unless every cell is in 1..n_cells and each leg starts where the previous one ended."""
    if not route:
        raise ValueError("the route has no legs")
    for a, b in route:
        for cell in (a, b):
            if not 1 <= cell <= n_cells:
                raise ValueError(
                    f"route leg {a}-{b}: cell {cell} is outside the corridor's cells 1..{n_cells}"
                )
        if a == b:
            raise ValueError(f"route leg {a}-{b} goes nowhere")
    for prev, leg in zip(route[:-1], route[1:], strict=True):
        end = leg_endpoints_m(prev, cell_length_m)[1]
        start = leg_endpoints_m(leg, cell_length_m)[0]
        if abs(end - start) > 1e-9:
            raise ValueError(
                f"route leg {leg[0]}-{leg[1]} starts at {start:.3f} m but leg {prev[0]}-{prev[1]} "
                f"ended at {end:.3f} m; legs must connect (e.g. 1-60,60-1)"
            )


__all__ = ["check_route", "format_route", "leg_endpoints_m", "parse_route"]
