"""A browser viewer of the map (viser, an optional extra: `pip install -e ".[viewer]"`): live during a run
(`neds-slam run --viewer`) and for saved maps (`neds-slam view`).

`scene` turns maps, poses and images into the arrays a viewer draws (numpy only); `server` draws them with
viser (imported only when a viewer is asked for); `live` is the run loop's throttled observer.
"""
