# The README's Python example: flights-3m as a scatter of distance x delay, in Datashader's words.
import sys, pandas as pd, amortile as ds
df = pd.read_csv(sys.argv[1] if len(sys.argv) > 1 else "data/flights-3m.csv.gz")
agg = ds.Canvas(plot_width=1920, plot_height=1080, y_range=(-60, 180)).points(df, "distance", "delay")
ds.shade(agg, cmap="fire", how="eq_hist").save(sys.argv[2] if len(sys.argv) > 2 else "flights.png")
print(f"{int(agg.sum())} of {len(df)} flights drawn; wrote", sys.argv[2] if len(sys.argv) > 2 else "flights.png")
