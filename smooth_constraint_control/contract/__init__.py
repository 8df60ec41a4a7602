"""The topic contract and the values every component shares."""
