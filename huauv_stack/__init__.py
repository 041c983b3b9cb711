"""huauv_stack."""
