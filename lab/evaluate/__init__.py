"""`deixis evaluate`: the reference's accuracy, pick and place protocols as commands."""
