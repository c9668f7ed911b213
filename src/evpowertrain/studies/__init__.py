"""Studies of the paper, each writing tidy tables, a summary and figures to a folder."""
