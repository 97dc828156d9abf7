import sys
from pathlib import Path

from exertion.samples import generate_all

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("sample_sessions")
for folder in generate_all(out):
    print(folder)
