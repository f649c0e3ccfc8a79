"""`deeptrack reproduce`: collect, split, cross-validate, train, track, report."""
