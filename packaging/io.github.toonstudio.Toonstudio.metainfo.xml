<?xml version="1.0" encoding="UTF-8"?>
<!-- AppStream metadata (freedesktop.org AppStream specification, "Desktop Applications") -->
<component type="desktop-application">
  <id>io.github.toonstudio.Toonstudio</id>
  <metadata_license>CC0-1.0</metadata_license>
  <project_license>MIT</project_license>
  <name>toonstudio</name>
  <summary>Turn cartoon turn-around drawings into 3D NURBS models</summary>
  <description>
    <p>
      toonstudio reads a character's turn-around drawings (two to eight views at any angles:
      front, three-quarter, profile, back) and builds a 3D model of NURBS surfaces, one per body
      part, following the TOON approach of Triki, Zaharia and Prêteux. The model is refined purely
      by drawing in 2D: an outline at any angle, a curve across views, a dragged point.
    </p>
    <p>
      Models go out as Rhino .3dm and STEP or IGES NURBS, and as glTF, OBJ and STL meshes with the
      parts' colours.
    </p>
  </description>
  <launchable type="desktop-id">io.github.toonstudio.Toonstudio.desktop</launchable>
  <provides>
    <binary>toonstudio</binary>
  </provides>
  <categories>
    <category>Graphics</category>
    <category>3DGraphics</category>
  </categories>
  <content_rating type="oars-1.1"/>
  <releases>
    <release version="0.1.0" date="2026-12-20"/>
  </releases>
</component>
