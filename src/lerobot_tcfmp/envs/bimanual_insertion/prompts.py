"""The four instructions of the TC-FMP paper for the insertion task, most abstract first."""

P1 = "Insert the dynamic adapter into the stationary adapter."
P2 = "Insert the white dynamic adapter into the black stationary adapter."
P3 = "Insert the white dynamic adapter with holes in the black stationary adapter with pegs."
P4 = (
    "Insert the white rectangular dynamic adapter with four holes at corners into the X-shaped "
    "black stationary adapter with pegs at corners."
)

PROMPTS: dict[str, str] = {"P1": P1, "P2": P2, "P3": P3, "P4": P4}


def resolve_instruction(instruction: str) -> str:
    """Map "P1".."P4" to the paper's prompt; any other non-empty string is returned unchanged.

    Raises:
        ValueError: if `instruction` is not a non-empty string.
    """
    if not isinstance(instruction, str) or not instruction.strip():
        raise ValueError(f"instruction must be a non-empty string or one of {list(PROMPTS)}, got {instruction!r}")
    return PROMPTS.get(instruction, instruction)
