# No target ships: the map's rectangles are all there is (the paper's world; the schema default).
