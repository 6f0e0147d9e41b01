"""Copy a tokens version for a GPU machine without the pooled ``embedding`` column (training reads
the captions and runs the text encoder itself): 20,020 garments go from 19 MB to about 4 MB.

    .venv/bin/python infra/gpu/pack_tokens.py out/train/tokens .carry/tokens
"""

import shutil
import sys
from pathlib import Path

import pyarrow.parquet as pq

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
if (src / "LATEST").is_file():
    src = src / (src / "LATEST").read_text().strip()
shutil.rmtree(dst, ignore_errors=True)
dst.mkdir(parents=True)
for f in src.iterdir():
    if f.name.startswith("shard-") and f.suffix == ".parquet":
        table = pq.read_table(f)
        pq.write_table(table.drop_columns(["embedding"]), dst / f.name, compression="zstd")
    elif f.is_file():
        shutil.copy(f, dst / f.name)
print(dst, round(sum(p.stat().st_size for p in dst.iterdir()) / 1e6, 2), "MB")
