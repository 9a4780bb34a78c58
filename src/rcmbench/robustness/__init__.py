"""Which of the paper's findings survive over the space of its unstated parameters (issue 17)."""
