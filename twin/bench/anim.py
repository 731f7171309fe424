def run(quick: bool = False) -> dict[str, float]:
    return {}
