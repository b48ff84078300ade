"""The trade-off study's error."""


class TradeoffError(ValueError):
    """Bad study input (an unknown mode, a case without data, too short an inflow series)."""
