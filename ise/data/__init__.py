"""Experience data: scripted collection into WebDataset shards with a Parquet index (design §3, §7)."""
