<?xml version='1.0' encoding='UTF-8'?>
<!-- PlotJuggler layout for a vdp-control run: x against x_d, x' against x_d', the command,
     and the phase portrait (x' against x) with the desired trajectory. -->
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="vdp" containers="1">
   <Container>
    <DockSplitter orientation="|" sizes="0.6;0.4" count="2">
     <DockSplitter orientation="-" sizes="0.333;0.333;0.334" count="3">
      <DockArea name="x and x_d">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range top="1" bottom="-1" left="0" right="1"/>
        <limitY/>
        <curve name="/vdp/state/x/position" color="#1f77b4"/>
        <curve name="/vdp/desired/points[0]/positions[0]" color="#000000"/>
       </plot>
      </DockArea>
      <DockArea name="x' and x_d'">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range top="1" bottom="-1" left="0" right="1"/>
        <limitY/>
        <curve name="/vdp/state/x/velocity" color="#1f77b4"/>
        <curve name="/vdp/desired/points[0]/velocities[0]" color="#000000"/>
       </plot>
      </DockArea>
      <DockArea name="command F">
       <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
        <range top="1" bottom="-1" left="0" right="1"/>
        <limitY/>
        <curve name="/vdp/command/wrench/force/x" color="#d62728"/>
       </plot>
      </DockArea>
     </DockSplitter>
     <DockArea name="phase portrait">
      <plot mode="XYPlot" style="Lines" flip_x="false" flip_y="false">
       <range top="1" bottom="-1" left="-1" right="1"/>
       <limitY/>
       <curve name="/vdp/state/x/[position;velocity]" curve_x="/vdp/state/x/position" curve_y="/vdp/state/x/velocity" color="#1f77b4"/>
       <curve name="/vdp/desired/points[0]/[positions[0];velocities[0]]" curve_x="/vdp/desired/points[0]/positions[0]" curve_y="/vdp/desired/points[0]/velocities[0]" color="#000000"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="1"/>
 <Plugins>
  <plugin ID="DataLoad MCAP"/>
  <plugin ID="ROS2 Topic Subscriber">
   <use_header_stamp value="true"/>
   <discard_large_arrays value="true"/>
   <max_array_size value="100"/>
   <selected_topics>
    <topic name="/vdp/state"/>
    <topic name="/vdp/desired"/>
    <topic name="/vdp/command"/>
   </selected_topics>
  </plugin>
 </Plugins>
</root>
