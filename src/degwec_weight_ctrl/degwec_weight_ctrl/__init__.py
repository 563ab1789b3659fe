"""Weight-index supervisor that steers accumulated DEG damage to a budget at a target time."""
