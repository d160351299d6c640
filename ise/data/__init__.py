"""Experience data: scripted collection into WebDataset shards with a Parquet index (SPEC §3, §7)."""
